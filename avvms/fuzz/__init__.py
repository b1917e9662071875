"""`python -m avvms.fuzz`: hostile frames to every port of a running vehicle, with pass criteria (docs/fuzzing.md).

Modules: `frames` (seeded hostile frame generators), `ports` (what each port is sent, and the guards), `targets`
(sending to a port: UDP links, the HIL port as a second client and as the lockstep client), `checks` (RSS, the
vehicle's time rate and hold, the counts logged), `run` (one run: processes, phases, report), `__main__` (the CLI).
"""
