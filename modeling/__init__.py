"""CasADi models: robot, cables, fields, PVFC law, tension distribution, controller, plant."""
