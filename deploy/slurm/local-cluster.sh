#!/bin/bash
# A one-node SLURM cluster on this machine for trying deploy/slurm/ (Debian's slurm-wlm 22.05 + munge, as
# root, without systemd). Not for production: Slurm has no listen-address setting, so slurmctld (6817) and
# slurmd (6818) listen on every interface while it runs; `local-cluster.sh stop` ends them.
#   deploy/slurm/local-cluster.sh start|stop        (then: export SLURM_CONF=/tmp/raap-slurm/slurm.conf)
set -euo pipefail
d=/tmp/raap-slurm
case "${1:-start}" in
start)
    command -v slurmctld >/dev/null || { echo "slurm-wlm is not installed (apt-get install slurm-wlm munge)" >&2; exit 1; }
    mkdir -p "$d/state" "$d/spool" /run/munge
    chown munge:munge /run/munge
    pgrep -x munged >/dev/null || runuser -u munge -- munged
    cat > "$d/slurm.conf" <<CONF
ClusterName=raap-local
SlurmctldHost=localhost(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd.pid
SlurmctldLogFile=$d/slurmctld.log
SlurmdLogFile=$d/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF=$d/slurm.conf
    slurmctld -c
    slurmd
    for _ in $(seq 50); do sinfo -h -o %T 2>/dev/null | grep -q idle && break; sleep 0.2; done
    sinfo
    ;;
stop)
    pkill -x slurmd || true
    pkill -x slurmctld || true
    ;;
esac
