"""Airflow DAG: the nightly raap ingest run.

raap-pipeline exits 99 when there is nothing new (`--nothing-new-exit-code 99`), which BashOperator's
`skip_on_exit_code` turns into a skipped task instead of a green one, so a dashboard shows the nights that
brought data. Exit 75 (another run holds the lock) is retried; 65 (rejected episodes) fails the task with the
good episodes already landed (the summary JSON, the log's last line, lists the rejects).
"""
from datetime import datetime, timedelta

from airflow import DAG
from airflow.operators.bash import BashOperator

with DAG(
    dag_id="raap_nightly_ingest",
    schedule="15 2 * * *",
    start_date=datetime(2026, 12, 1),
    catchup=False,
    max_active_runs=1,
    default_args={"retries": 3, "retry_delay": timedelta(minutes=10)},
) as dag:
    BashOperator(
        task_id="raap_pipeline_run",
        # The run id is Airflow's, so a retried or cleared task of a night that already committed is a no-op.
        bash_command="raap-pipeline run /etc/raap/nightly.toml --run-id 'airflow-{{ ds }}' --nothing-new-exit-code 99",
        skip_on_exit_code=99,
        env={"RAAP_HOME": "/var/lib/raap/home"},
        append_env=True,
    )
