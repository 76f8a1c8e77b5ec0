"""MAVLink 2 SITL vehicle: the generated controllers and plant of the offline harness,
flown behind PX4-style UDP links on one simulation clock (docs/sitl.md)."""
