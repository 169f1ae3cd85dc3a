"""Headless visualisation of HOI sequences (MuJoCo offscreen rendering)."""
