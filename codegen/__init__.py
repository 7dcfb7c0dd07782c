"""CasADi Functions -> C sources with a stable API."""
