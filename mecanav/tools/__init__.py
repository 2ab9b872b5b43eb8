"""Operator tools behind the ``mecanav`` command: echo, pub, call, ls, up, router."""
