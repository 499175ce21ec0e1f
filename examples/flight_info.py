"""Prints shell assignments for flying one flight of a plan in the simulator.

Usage: python3 flight_info.py PLAN FLIGHT  ->  COLOUR='#rrggbb' START='x,y,d' CAP=thin LATENCY=0.15
The can's colour and cap of plan-spray's flight FLIGHT (1-based; one cap per flight), a take-off
point on the ground below the middle of its paths, 2 m out from the wall, and the valve latency
the plan was made for (the crew's calibration of their valve, given to the simulated valve).
Standard library only.
"""
import json
import sys

plan = json.load(open(sys.argv[1]))
flight = plan["flights"][int(sys.argv[2]) - 1]
a, b = flight["paths"]
xs = [p[0] for path in plan["paths"][a:b] for p in path["points"]]
ground = -plan.get("wall", {}).get("origin_height", 0.0)
first = plan["paths"][a]
cap = first.get("cap", "thin")
latency = first.get("spray", {}).get("latency", 0.15)
print(
    f"COLOUR='{flight['color']}' START='{(min(xs) + max(xs)) / 2:.2f},{ground:.2f},2' "
    f"CAP={cap} LATENCY={latency}"
)
