logging: {level: warn, modules: {capture: debug}}
