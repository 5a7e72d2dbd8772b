<?xml version="1.0" encoding="UTF-8" ?>
<!-- shearpiezo_ros's Fast DDS defaults (Fast DDS 2.x: Jazzy), used by the package's processes
     only when the user has set no profile of their own (shearpiezo_ros/dds_profile.py).
     Fast DDS's own defaults announce a participant and heartbeat a reliable writer every 3 s:
     a new process (`shearpiezo param set`) then waited up to 3 s to see the running nodes, and
     a finished run up to 3 s for its last samples' acknowledgements. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="shearpiezo_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="shearpiezo_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
