# A SLURM cluster through hydra-submitit-launcher: one job per run, one CPU each (training uses
# one torch thread). Set the partition (and account) of your cluster:
#   python -m hydraulic_hop.train -m experiment=paper_b hydra/launcher=slurm \
#       hydra.launcher.partition=cpu
# submitit writes each job's logs under the sweep directory's .submitit/.
defaults:
  - submitit_slurm

timeout_min: 120  # a 10k-frame pogo run takes 1-2 minutes; paper B's 5e5 steps about an hour
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
mem_gb: 4  # a run with a 500k-transition buffer peaks near 0.6 GB
