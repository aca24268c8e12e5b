"""Lightning callbacks: attention-map writer, image logging."""
