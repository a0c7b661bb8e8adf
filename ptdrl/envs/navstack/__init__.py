"""What move_base was in the paper: rolling cost-map, global planner, (later) DWA."""
