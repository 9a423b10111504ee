# Added to compose.yaml's settings: environment and volumes are merged by key/target.
x-sros2-env: &sros2-env
  ROS_SECURITY_KEYSTORE: /keystore
  ROS_SECURITY_ENABLE: "true"
  ROS_SECURITY_STRATEGY: Enforce

services:
  planner:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_planner
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_planner:/keystore/enclaves/probe_planner:ro
  driver:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_driver_sim
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_driver_sim:/keystore/enclaves/probe_driver_sim:ro
  vision:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_vision_sim
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_vision_sim:/keystore/enclaves/probe_vision_sim:ro
  executive:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_executive
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_executive:/keystore/enclaves/probe_executive:ro
  scene:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_scene
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_scene:/keystore/enclaves/probe_scene:ro
  recorder:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_recorder
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_recorder:/keystore/enclaves/probe_recorder:ro
  tools:
    environment:
      <<: *sros2-env
      ROS_SECURITY_ENCLAVE_OVERRIDE: /probe_operator
    volumes:
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/public:/keystore/public:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/governance.p7s:/keystore/enclaves/governance.p7s:ro
      - ${PROBE_KEYSTORE:?set PROBE_KEYSTORE}/enclaves/probe_operator:/keystore/enclaves/probe_operator:ro
