"""Thin rclpy nodes: message conversion, parameters, callbacks. Algorithms live in the core."""
