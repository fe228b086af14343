"""The node executables, one module each; NODES names them in graph order."""
NODES = ('feature_matcher', 'ego_motion', 'surround_monitor')
