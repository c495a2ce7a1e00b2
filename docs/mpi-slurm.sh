#!/bin/bash
# A granular tail study over 4 nodes of a Slurm cluster (see the guide:
# docs/guide/src/tutorials/cluster.md and reference/mpi.md). Build first, on a login node with the same MPI
# as the compute nodes:
#     cargo build --release --features mpi
# Submit:        sbatch docs/mpi-slurm.sh
# Continue:      sbatch docs/mpi-slurm.sh resume   (after a time-out or scancel)
#
#SBATCH --job-name=granular-tail
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1        # one rank per node ...
#SBATCH --cpus-per-task=32         # ... using all its cores (rayon)
#SBATCH --time=12:00:00
#SBATCH --signal=TERM@300          # SIGTERM 5 min before the limit: checkpoint, exit 130
#SBATCH --output=granular-%j.out

set -euo pipefail
BIN=./target/release/granular
# the site's MPI plugin (Open MPI: pmix; MPICH: usually pmi2); see `srun --mpi=list`
MPI=${GRANULAR_SRUN_MPI:-pmix}
CK=tail-r05.ck

if [ "${1:-}" = resume ]; then
    # any number of ranks (at most the number of replicas) continues the run
    srun --mpi="$MPI" "$BIN" resume "$CK" --quiet
else
    # 64 replicas: 16 per rank; the JSON is the single-process run's, bit for bit
    srun --mpi="$MPI" "$BIN" tail --restitution 0.5 --particles 200000 --replicas 64 \
        --collisions 20000 --seed 1 --quiet \
        --json tail-r05.json --csv tail-r05.csv --plot tail-r05.png \
        --checkpoint "$CK" --checkpoint-every 1800
fi
# A phase-diagram sweep distributes its runs the same way (by cost, the
# JSON is the single-process one):
#   srun --mpi="$MPI" "$BIN" phase --full --quiet --json phase.json --plot phase.png \
#       --checkpoint phase.ck --checkpoint-every 1800
