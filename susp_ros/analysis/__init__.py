"""What a run means: the paper's numbers, comparison tables and plots, the road targets, runs read
back from bags, their checks and the animation. Above the engine and the bags, below the programs."""
