"""The guidance layer of the paper (Section 3): scenario, topology, potential field,
assembly points, position allocation, Dubins planning, path following and the mission.

Everything is SI and radians; x north, y east, h up; heading psi measured from +x (north)
towards +y (east), so a right (starboard) turn has psi increasing.
"""
