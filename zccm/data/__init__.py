"""Runs as files: MCAP recording, reading and replay, the ROS 2 export, the live view."""
