"""What sim, robot and replay share (numpy only).

- `frame`: `SensorFrame`, one reading of everything the robot senses;
- `bus_model`: the servo bus schedule (which joints are read each tick, and when);
- `sensor_model`: the sensor presets (`robot`, `train`) and `SensorConfig`;
- `attitude`: the one attitude filter; `estimator`: the body-velocity estimator;
- `pipeline`: `ObservationPipeline`, readings -> the policy's observation;
- `observation`: the layout and `build_observation`; `action_mapping`: action -> CPG command;
- `periods`: the control periods; `cpg_config`: the CPG from config;
- `policy_spec`: `PolicySpec`, the contract an exported policy carries.
"""
