# Placeholder, completed with the node (issue 2).
/**:
  ros__parameters:
    autostart: true
