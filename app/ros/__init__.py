"""Live from a running robot: ROS 2 JointState topics over DDS, without a ROS installation.

* :mod:`app.ros.types`: the ROS 2 message types as cyclonedds ``IdlStruct`` classes (the
  DDS names ROS 2 uses: ``rt/<topic>``, ``sensor_msgs::msg::dds_::JointState_``).
* :mod:`app.ros.qos`: sensor-data and reliable QoS, ``ROS_DOMAIN_ID``, a loopback config.
* :mod:`app.ros.feed`: the subscription: checked messages in time order, stalls, restarts
  and rate changes said once.
* :mod:`app.ros.watch`: ``torque-contact watch``, the analyzer's pairing, tare and outputs
  on the live stream.
* :mod:`app.ros.publish`: ``torque-contact publish LOG``.

Needs ``cyclonedds`` (the ``live`` extra); nothing here is imported by the rest of the app
unless a live command or ``--live`` asks for it.
"""
