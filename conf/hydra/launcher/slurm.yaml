# A SLURM cluster through hydra-submitit-launcher: one job per run, one CPU each (training uses
# one torch thread). Set the partition (and account) of your cluster:
#   python -m hydraulic_hop.train -m experiment=paper_b hydra/launcher=slurm \
#       hydra.launcher.partition=cpu
# submitit writes each job's logs under the sweep directory's .submitit/.
#
# A job stopped by its time limit or a preemption goes on by itself: submitit signals it
# (SIGUSR2, signal_delay_s before the limit; on preemption where the cluster sets
# SlurmctldParameters=preempt_send_user_signal), the run saves a resume point at the end of its
# batch and submitit requeues the job (the launcher's checkpoint method resubmits the same call);
# the requeued job finds that resume point in its own run directory and continues the run
# exactly (learn/interrupt.py, learn/train.py). SIGTERM (scancel, a preemption without the user
# signal) saves the same way and stops the job; a job Slurm requeues itself continues too.
defaults:
  - submitit_slurm

timeout_min: 120  # a 10k-frame pogo run takes 1-2 minutes; paper B's 5e5 steps about an hour
# Requeues after a time limit (preemptions don't count): a run may take up to 6 x timeout_min;
# then the job fails, and `python -m hydraulic_hop.train resume=RUN_DIR` continues it by hand.
max_num_timeout: 5
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
mem_gb: 4  # a run with a 500k-transition buffer peaks near 0.6 GB
