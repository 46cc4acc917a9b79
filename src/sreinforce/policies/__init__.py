"""Policies: the torch network (nn) and the numpy-only formula policy (symbolic)."""
