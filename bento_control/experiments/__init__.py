"""Experiments: many recorded sessions in worker processes, each evaluated from its bag.

:mod:`.sessions` is one session (what it is, and running it in a worker on either engine);
:mod:`.pool` runs many on Dask workers (a local cluster, or a scheduler's); :mod:`.sweep`
parses and checks ``--set NODE.PARAM=V1,V2``; :mod:`.tables` averages the rows;
:mod:`.manifest` records what ran. ROS-free: a graph session is a ``bento launch`` process.
"""
