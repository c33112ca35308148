"""The collaboration application: workcell, simulation, robot, occupancy and planning loop."""
