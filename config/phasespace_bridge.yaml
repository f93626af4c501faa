# phasespace_bridge: PhaseSpace markers -> phasespace/markers (sensor_msgs/PointCloud2).
# Use: phasespace_bridge --ros-args --params-file config/phasespace_bridge.yaml
/**:
  ros__parameters:
    # udp: marker datagrams from `spot-gripper phasespace-forward` (ground station) or
    #      `spot-gripper phasespace-emulate`; owl: PhaseSpace's owl.py installed on this machine.
    source: udp
    udp:
      port: 31535                # next to SPOT's rigid-body datagram port 31534
      # 127.0.0.1 hears only this machine (safe default, the emulator and tests). To hear a
      # ground station, set the Pi's own address (or 0.0.0.0) AND allowed_sender below.
      bind_address: 127.0.0.1
      allowed_sender: ""         # IPv4 of the ground station; empty accepts any sender
      max_markers: 512           # datagrams announcing more are counted malformed
      receive_buffer_bytes: 0    # SO_RCVBUF; 0 keeps the system default
    owl:
      server: ""                 # PhaseSpace server, host or host:offset (source owl only)
      frequency: 240.0           # Hz, at most 960
      streaming: 1               # 1 TCP, 2 UDP unicast, 3 UDP broadcast
      slave: false               # true: join a session another client configured
      options: ""                # extra initialize options, e.g. "profile=all120"
      timeout_s: 5.0
    frame_id: phasespace
    # Output x,y,z from signed server axes. SPOT aligns the table as x-y with z up: "x,y,z".
    # A server left at PhaseSpace's Y-up default: "x,-z,y". Mirror images are rejected.
    axes: "x,y,z"
    # When several frames are queued at once (a network bunch, or the bridge fell behind),
    # publish the newest and at most this many right behind it; older ones are skipped.
    backlog_frames: 2
    clock:
      window_s: 5.0              # capture->ROS offset = min(arrival - capture) over this window
      reset_threshold_s: 1.0     # capture time going back this much = server restarted
    qos:
      reliability: reliable      # reliable matches every subscriber; or best_effort
      depth: 10
    diagnostics:
      period_s: 1.0
