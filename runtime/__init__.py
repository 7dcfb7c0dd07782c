"""Co-simulation and verification: master loop, plants, sensing, metrics, verdicts, report, `pvfc verify`."""
