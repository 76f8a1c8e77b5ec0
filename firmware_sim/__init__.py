"""MAVLink SITL vehicle (issue 4): runs the generated controllers as onboard code would."""
