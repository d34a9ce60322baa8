"""Navigation: free-space waypoints for ``go_near`` / ``go_between`` commands."""

from .graph import free_space_graph
from .waypoints import NavigationError, go_between, go_near, waypoints_for

__all__ = ["NavigationError", "free_space_graph", "go_between", "go_near", "waypoints_for"]
