"""Robot bridge: serial link to the AutoNoMouse and the bench robot."""
