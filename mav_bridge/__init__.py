"""MAVLink layer shared by the autopilot and the plant, and the MAVLink->Zenoh bridge."""
