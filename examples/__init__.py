"""The examples the docs use, shipped as package data: `pvfc example NAME --out DIR` copies one."""
