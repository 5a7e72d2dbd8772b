"""The paper's experiments, ROS-free: what the experiment drivers call on recorded signals.

Modules: ``frf`` (chirp excitation, H1 estimates with coherence, the plant's FRF set),
``modal`` (f1 and damping: half-power bandwidth and a modal fit; H0 from the low-frequency
plateau of H22), ``closed_loop`` (closed-loop responses under PPF, peak reduction, the
change at 15 Hz, margins), ``time_response`` (steady amplitude, settling, saturation, the
linear limit), ``tuner`` (PPF settings from identified FRFs), ``summary`` (the JSON keys),
``model_only`` (every figure straight from the reduced model), ``plots`` (PNG files),
``identify`` (the identification's chirp and estimates on recorded signals).

All of these are ROS-free. ``graph`` runs the composed lockstep graph with an excitation
node and records it (the one module here that imports rclpy); ``drivers`` holds one driver
per experiment (graph runs or the model only -> figures, notes, plots), which
``shearpiezo experiment`` calls.
"""
