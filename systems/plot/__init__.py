"""Plot: ``ecs-anim plot``, a graph editor's picture of curves (matplotlib)."""
