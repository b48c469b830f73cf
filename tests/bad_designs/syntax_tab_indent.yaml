# bad design: a tab character where YAML needs spaces
plant:
	gain: 1.0
