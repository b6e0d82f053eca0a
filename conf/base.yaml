# What every app reads: the seed, the device, and the run folders (each app's primary config starts here
# and adds only the groups it reads, so that an override no app reads is an error, not a no-op).
seed: 0
device: cpu
overwrite: false  # true: write into a hydra.run.dir that holds another run's results (mestereo.apps.rundir)

hydra:
  callbacks:
    run_folders:  # a folder of its own for every run; no silent overwrite
      _target_: mestereo.apps.rundir.RunFolders
