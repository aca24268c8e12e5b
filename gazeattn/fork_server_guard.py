"""Imported first by the job fork server (gazeattn.job_process): the server dies with the process that started
it, at once, even under `kill -9` and in the middle of its own imports, and its jobs (PR_SET_PDEATHSIG on the
server) with it. Left to itself the server only exits after it notices the end of its pipe and tears down an
interpreter holding torch and Lightning, seconds on a busy machine, while the jobs of a killed pipeline run on."""

from __future__ import annotations

import os

from gazeattn.workers import die_with_parent

SERVER_PARENT_ENV = "GAZEATTN_FORK_SERVER_PARENT"  # the pid of the process that starts the fork server

if os.environ.get(SERVER_PARENT_ENV):
    die_with_parent(int(os.environ[SERVER_PARENT_ENV]))
