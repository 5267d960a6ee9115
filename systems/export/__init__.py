"""ecs-anim export: the command and its registry of formats (command.py)."""
