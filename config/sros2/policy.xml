<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access control of the ds_testbed graph: which node may publish and subscribe
     what (docs/ros_notes.md section 8). One enclave per node, as scripts/ds_test.sh starts
     them (one process each, with enclave /ds_testbed/NODE when ROS_SECURITY_ENABLE=true).
     test/test_graph.py checks it against the topics the nodes really use. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/ds_testbed/plant_sim">
      <profiles>
        <profile ns="/" node="plant_sim">
          <topics publish="ALLOW">
            <topic>clock</topic>
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/config</topic>
            <topic>testbed/sensors</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>diagnostics</topic>
            <topic>testbed/config</topic>
            <topic>testbed/excitation</topic>
            <topic>testbed/recorded</topic>
            <topic>testbed/valve_command</topic>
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
    <enclave path="/ds_testbed/hydraulic_controller">
      <profiles>
        <profile ns="/" node="hydraulic_controller">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/config</topic>
            <topic>testbed/valve_command</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>diagnostics</topic>
            <topic>testbed/config</topic>
            <topic>testbed/program_command</topic>
            <topic>testbed/sensors</topic>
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
    <enclave path="/ds_testbed/ds_controller">
      <profiles>
        <profile ns="/" node="ds_controller">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/config</topic>
            <topic>testbed/program_command</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>diagnostics</topic>
            <topic>testbed/config</topic>
            <topic>testbed/excitation</topic>
            <topic>testbed/sensors</topic>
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
    <enclave path="/ds_testbed/signal_generator">
      <profiles>
        <profile ns="/" node="signal_generator">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/config</topic>
            <topic>testbed/excitation</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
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
    <enclave path="/ds_testbed/recorder">
      <profiles>
        <profile ns="/" node="recorder">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/config</topic>
            <topic>testbed/recorded</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>diagnostics</topic>
            <topic>testbed/applied_command</topic>
            <topic>testbed/config</topic>
            <topic>testbed/excitation</topic>
            <topic>testbed/program_command</topic>
            <topic>testbed/sensors</topic>
            <topic>testbed/valve_command</topic>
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
    <enclave path="/ds_testbed/frf_analyzer">
      <profiles>
        <profile ns="/" node="frf_analyzer">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/config</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>diagnostics</topic>
            <topic>testbed/config</topic>
            <topic>testbed/sensors</topic>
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
    <enclave path="/ds_testbed/hardware_bridge">
      <profiles>
        <profile ns="/" node="hardware_bridge">
          <topics publish="ALLOW">
            <topic>clock</topic>
            <topic>diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>testbed/applied_command</topic>
            <topic>testbed/config</topic>
            <topic>testbed/sensors</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>diagnostics</topic>
            <topic>testbed/config</topic>
            <topic>testbed/excitation</topic>
            <topic>testbed/program_command</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/change_state</service>
            <service>~/describe_parameters</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_state</service>
            <service>~/get_transition_graph</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
