"""Flying a plan over MAVLink: ``swarmplan fly`` and what reads its logs.

* :mod:`~swarmplan.fly.items`: a vehicle's exported ``.plan`` document as the MAVLink
  items of its mission, fence and rally point lists, and their comparison with what a
  vehicle sends back (pure);
* :mod:`~swarmplan.fly.link`: one vehicle's MAVLink connection (pymavlink): the mission
  protocol both ways, parameters, arming, modes, its tlog;
* :mod:`~swarmplan.fly.progress`: where a vehicle is against its plan and its execution
  envelope (pure);
* :mod:`~swarmplan.fly.session`: the flight: prepare, upload and verify, start together,
  monitor, Ctrl-C;
* :mod:`~swarmplan.fly.flown`: the tracks of a flight's tlogs against the plan (per
  waypoint, arrival spread, closest approach, fence clearance).
"""
