image_width: !!binary 640
