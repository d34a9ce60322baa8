"""Navigation: free-space waypoints for ``go_near`` / ``go_between`` commands, as typed values."""

from .graph import free_space_graph
from .types import NavStep, Route, Waypoint
from .waypoints import NavigationError, go_between, go_near, plan_route, waypoints_for

__all__ = ["NavStep", "NavigationError", "Route", "Waypoint", "free_space_graph", "go_between", "go_near",
           "plan_route", "waypoints_for"]
