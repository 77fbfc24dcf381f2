"""Command-line helpers for people without the ``ros2`` CLI (see docs/ros.md).

python -m findshape_ros.tools.instruct "collect the red boxes"    # ros2 topic pub --once
python -m findshape_ros.tools.echo status                          # ros2 topic echo
python -m findshape_ros.tools.bag_to_gif out/demo/bag run.gif      # frames of a bag
python -m findshape_ros.bag record out/bag                         # ros2 bag record
"""
