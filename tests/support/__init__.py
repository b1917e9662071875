"""Helpers shared by the test kinds: child processes (`processes`), the kinematic test vehicle of the GCS harness
(`kinematic_vehicle`), vehicle-time waits (`vehicle_time`) and the unit/simulation guard (`socket_guard`). Free
ports come from `avvms.ports`, the MAVLink ground station from `avvms.scenarios.gcs_client`."""
