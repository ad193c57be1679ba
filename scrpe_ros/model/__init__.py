"""The robot and its errors: description, robot and errors files, error layout, kinematics."""
