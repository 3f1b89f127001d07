# The policy on fake_robot (the simulated arm behind ros2_control's topics) through joint_bridge:
# what joint_bridge.launch.yaml does on your robot, with a robot to try it on.
#   ros2 launch symrl_ros2_control fake_robot.launch.yaml policy:=learn/policy.json
#   (here: ros_ws/install/symrl_common/lib/symrl_common/launch symrl_ros2_control fake_robot.launch.yaml ...)
launch:
  - arg:
      name: policy
      description: the policy.json the policy node runs (symrl_demos robot or learn writes it)
  - node:
      pkg: symrl_ros2_control
      exec: fake_robot
      name: fake_robot
      param:
        - from: $(find-pkg-share symrl_ros2_control)/config/fake_robot.params.yaml
  - node:
      pkg: symrl_ros2_control
      exec: joint_bridge
      name: joint_bridge
      param:
        - from: $(find-pkg-share symrl_ros2_control)/config/joint_bridge.params.yaml
  - node:
      pkg: symrl_learning
      exec: policy
      name: policy
      param:
        - name: policy
          value: $(var policy)
        - name: plant
          value: arm
