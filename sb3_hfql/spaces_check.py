"""Deprecated path: moved to ``sb3_hfql.spaces`` (removed in 0.4)."""

from sb3_hfql._moved import alias

alias(__name__, "sb3_hfql.spaces")
