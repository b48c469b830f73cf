# bad design: a PyYAML object tag that would run a shell command
name: !!python/object/apply:os.system ["touch nrcgen_tag_executed"]
