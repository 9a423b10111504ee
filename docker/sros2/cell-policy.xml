<?xml version="1.0" encoding="UTF-8"?>
<policy version="0.2.0">
  <enclaves>
    <enclave path="/probe_planner">
      <profiles>
        <profile ns="/" node="probe_planner">
          <topics publish="ALLOW">
            <topic>execute</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>plan</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/probe_driver_sim">
      <profiles>
        <profile ns="/" node="probe_driver_sim">
          <topics subscribe="ALLOW">
            <topic>execute</topic>
            <topic>cancel</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>tip_poses</topic>
            <topic>joint_states</topic>
            <topic>object_pose</topic>
            <topic>execution_status</topic>
            <topic>disturbances</topic>
            <topic>clock</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/probe_executive">
      <profiles>
        <profile ns="/" node="probe_executive">
          <actions execute="ALLOW">
            <action>reorient</action>
          </actions>
          <services request="ALLOW">
            <service>plan</service>
          </services>
          <topics publish="ALLOW">
            <topic>execute</topic>
            <topic>cancel</topic>
            <topic>executive_events</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>execution_status</topic>
            <topic>object_pose_measured</topic>
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/probe_vision_sim">
      <profiles>
        <profile ns="/" node="probe_vision_sim">
          <topics subscribe="ALLOW">
            <topic>object_pose</topic>
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>object_pose_measured</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/probe_recorder">
      <profiles>
        <profile ns="/" node="probe_recorder">
          <topics subscribe="ALLOW">
            <topic>execute</topic>
            <topic>tip_poses</topic>
            <topic>joint_states</topic>
            <topic>object_pose</topic>
            <topic>execution_status</topic>
            <topic>scene</topic>
            <topic>clock</topic>
            <topic>object_pose_measured</topic>
            <topic>disturbances</topic>
            <topic>executive_events</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/probe_scene">
      <profiles>
        <profile ns="/" node="probe_scene">
          <topics subscribe="ALLOW">
            <topic>execute</topic>
            <topic>tip_poses</topic>
            <topic>object_pose</topic>
            <topic>execution_status</topic>
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>scene</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/probe_operator">
      <profiles>
        <profile ns="/" node="probe_operator">
          <services request="ALLOW">
            <service>plan</service>
          </services>
          <actions call="ALLOW">
            <action>reorient</action>
          </actions>
          <topics publish="ALLOW">
            <topic>cancel</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="DENY">
            <topic>execute</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>execution_status</topic>
            <topic>tip_poses</topic>
            <topic>joint_states</topic>
            <topic>object_pose</topic>
            <topic>object_pose_measured</topic>
            <topic>disturbances</topic>
            <topic>executive_events</topic>
            <topic>scene</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>/probe_plan_client_*</service>
            <service>/_ros2cli*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
