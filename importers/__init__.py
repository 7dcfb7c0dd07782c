"""Readers of other toolboxes' robot models, converted into pvfc specs (`pvfc import`): CASPR's XML (caspr).

They read file formats and choose a task that fits the robot; the robot's mathematics stays in modeling/.
"""
