"""Language-commanded pick episodes (issue 6): spec, perception modes, rig, runner, report.

The perception modes' names (``modes``) import nothing heavy, for the command line's help.
"""
