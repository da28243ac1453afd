CREATE TABLE jobs (
	job_id VARCHAR(64) NOT NULL, 
	name VARCHAR(100) NOT NULL, 
	family VARCHAR(32) NOT NULL, 
	spec JSON NOT NULL, 
	source TEXT, 
	output_dir TEXT, 
	swept JSON NOT NULL, 
	param_keys JSON NOT NULL, 
	n_runs INTEGER NOT NULL, 
	max_attempts INTEGER NOT NULL, 
	created_at FLOAT NOT NULL, 
	PRIMARY KEY (job_id)
);

CREATE INDEX ix_jobs_name ON jobs (name);

CREATE TABLE lmee_meta (
	key VARCHAR(64) NOT NULL, 
	value VARCHAR(200) NOT NULL, 
	PRIMARY KEY (key)
);

CREATE TABLE runs (
	run_id VARCHAR(64) NOT NULL, 
	seq INTEGER NOT NULL, 
	job_id VARCHAR(64) NOT NULL, 
	family VARCHAR(32) NOT NULL, 
	scene TEXT NOT NULL, 
	params JSON NOT NULL, 
	output_dir TEXT, 
	state VARCHAR(16) NOT NULL, 
	attempts INTEGER NOT NULL, 
	max_attempts INTEGER NOT NULL, 
	worker VARCHAR(200), 
	slurm_job VARCHAR(40), 
	claim_token VARCHAR(32), 
	lease_expires_at FLOAT, 
	created_at FLOAT NOT NULL, 
	claimed_at FLOAT, 
	heartbeat_at FLOAT, 
	finished_at FLOAT, 
	progress_step INTEGER, 
	progress_steps INTEGER, 
	progress_lambda FLOAT, 
	failure_class VARCHAR(40), 
	failure_message TEXT, 
	log_path TEXT, 
	PRIMARY KEY (run_id), 
	FOREIGN KEY(job_id) REFERENCES jobs (job_id)
);

CREATE INDEX ix_runs_family ON runs (family);

CREATE INDEX ix_runs_seq ON runs (seq);

CREATE INDEX ix_runs_state_lease ON runs (state, lease_expires_at);

CREATE INDEX ix_runs_state_seq ON runs (state, seq);

CREATE INDEX ix_runs_state_slurm ON runs (state, slurm_job);

CREATE TABLE curve_points (
	run_id VARCHAR(64) NOT NULL, 
	step INTEGER NOT NULL, 
	lam FLOAT NOT NULL, 
	omega FLOAT, 
	"dR" FLOAT, 
	stress FLOAT, 
	stress_dimless FLOAT, 
	min_det_f FLOAT, 
	lm_volume_change FLOAT, 
	newton_iterations INTEGER, 
	cutbacks INTEGER, 
	electro_iterations INTEGER, 
	PRIMARY KEY (run_id, step), 
	FOREIGN KEY(run_id) REFERENCES runs (run_id) ON DELETE CASCADE
);

CREATE TABLE job_runs (
	job_id VARCHAR(64) NOT NULL, 
	run_id VARCHAR(64) NOT NULL, 
	position INTEGER NOT NULL, 
	params JSON NOT NULL, 
	PRIMARY KEY (job_id, run_id), 
	FOREIGN KEY(job_id) REFERENCES jobs (job_id) ON DELETE CASCADE, 
	FOREIGN KEY(run_id) REFERENCES runs (run_id) ON DELETE CASCADE
);

CREATE INDEX ix_job_runs_run ON job_runs (run_id);

CREATE TABLE results (
	run_id VARCHAR(64) NOT NULL, 
	omega0 FLOAT, 
	omega0_dimless FLOAT, 
	gauge_factor FLOAT, 
	gauge_fit VARCHAR(200), 
	gamma FLOAT, 
	gamma_path FLOAT, 
	tortuosity FLOAT, 
	n_necks INTEGER, 
	n_droplets INTEGER, 
	lambda_max FLOAT, 
	"dR_at_lambda_max" FLOAT, 
	secant_at_lambda_max FLOAT, 
	error_estimate FLOAT, 
	error_method VARCHAR(40), 
	dofs INTEGER, 
	cells INTEGER, 
	h FLOAT, 
	radius FLOAT, 
	mu FLOAT, 
	length FLOAT, 
	ranks INTEGER, 
	memory_peak_mb FLOAT, 
	percolates BOOLEAN, 
	wall_time_s FLOAT, 
	timings JSON NOT NULL, 
	record JSON NOT NULL, 
	arrays_path TEXT, 
	stored_at FLOAT NOT NULL, 
	PRIMARY KEY (run_id), 
	FOREIGN KEY(run_id) REFERENCES runs (run_id) ON DELETE CASCADE
);

CREATE INDEX ix_results_gamma ON results (gamma);

CREATE INDEX ix_results_gauge_factor ON results (gauge_factor);
