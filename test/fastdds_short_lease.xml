<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fault tests only: a participant that dies without saying goodbye (SIGKILL) leaves the ROS
     graph after 2 s instead of Fast DDS's default 20 s lease. The plant decides "the controller
     is gone" from the graph, so this only shortens how long the test waits for that. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="planar_arm_fault_tests" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>2</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
