<?xml version="1.0" encoding="UTF-8" ?>
<!-- shearpiezo_ros's Fast DDS defaults (Fast DDS 3.x: Kilted), used by the package's processes
     only when the user has set no profile of their own (shearpiezo_ros/dds_profile.py); the
     same settings as fastdds_profiles_v2.xml, in Fast DDS 3's element names. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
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
        <heartbeat_period><sec>0</sec><nanosec>100000000</nanosec></heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
