"""The harvest app services: gripper tests now, the autonomous loop later."""
