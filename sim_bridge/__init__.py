"""sim_bridge: a simulated drone that speaks MAVLink and the AR.Drone 2.0 protocol on the wire."""
