"""Benchmarks and embedded builds of the generated controller: `pvfc bench`, `pvfc embedded`."""
