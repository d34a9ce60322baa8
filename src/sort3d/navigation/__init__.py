"""Navigation: free-space waypoints for ``go_near`` / ``go_between`` commands."""

from .waypoints import NavigationError, free_space_graph, go_between, go_near, waypoints_for

__all__ = ["NavigationError", "free_space_graph", "go_between", "go_near", "waypoints_for"]
