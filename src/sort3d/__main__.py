"""``python -m sort3d`` runs the command line."""

from .cli import main

main()
