"""Camera ids in ROS names: ``ros_token`` keeps a valid id as it is and turns any other into a
name that rcl accepts in a node-name remap rule and a topic, never the same for two ids."""

import re

from ttcx_core.names import ros_token, topic_camera_image


def test_ids_that_are_ros_names_stay_as_they_are():
    assert [ros_token(c) for c in ('1', 'A0', 'cluster_1')] == ['1', 'A0', 'cluster_1']
    assert topic_camera_image('3') == '/ttcx/camera_3/image'


def test_other_ids_become_distinct_tokens_that_rcl_accepts():
    ids = ['2084-A', '2084_A', '2084#A', '-12345', 'cluster_1_2_#17more', 'a:b', 'ü', '###',
           '2084.A', '_x', 'x__y', 'x_']
    tokens = [ros_token(c) for c in ids]
    assert len(set(tokens)) == len(ids)
    assert all(re.fullmatch(r'[A-Za-z0-9]+(_[A-Za-z0-9]+)*', t) for t in tokens), tokens
    assert tokens[0] == '2084_A_fe6d4f' and tokens[1] == '2084_A'
    import rclpy
    from rclpy.context import Context
    from rclpy.validate_full_topic_name import validate_full_topic_name
    for t in tokens:
        validate_full_topic_name(topic_camera_image(t))  # raises on an invalid name
        context = Context()  # the remap rule the launcher passes: rcl's lexer refuses "__"
        rclpy.init(context=context, args=['--ros-args', '-r', f'__node:=controller_{t}'])
        rclpy.shutdown(context=context)
